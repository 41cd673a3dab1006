"""Static pictures and the HTML report: matplotlib figures of analysis data objects
(``figures``), and one self-contained HTML file of them (``html``)."""
