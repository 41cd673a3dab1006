"""Commented templates of a tire file and a rig file (``rigreplay new``; issue #38, item 8): every key
with its unit, what it is, where a lab gets it, and the value of the paper's tire 2 / dynamometer
(docs/model.md) as a start. They load as they are (tests/replay/test_new.py)."""
from __future__ import annotations

TIRE = '''\
# A tire file for rigreplay (docs/model.md): the ring-on-sidewall model of the tire and its LuGre
# friction with the drum. Start values: the paper's tire 2. Replace what you know; `rigreplay fit`
# fits mu_s, mu_c, ct and the stiffness law's scale from your logs.
name = "my_tire"             # how the outputs name this tire

# the ring (tread and belt) and its sidewall
radius_m = 0.27               # rolling radius R [m]: `rigreplay analyze` warns (rolling_radius) when the
                              # log's drum and hub speeds say otherwise
jr_kgm2 = 0.4                 # the ring's moment of inertia J_r [kg m^2] (the tire's, less the rim's)
ct_nms_per_rad = 1.5          # sidewall torsional damping C_T [N m s/rad] (fitted by `rigreplay fit`)
kt_nm_per_rad = 8000.0        # sidewall torsional stiffness K_T [N m/rad], constant; or, for a
                              # stiffness that changes with the twist, a [kt_table] (below) instead
# [kt_table]                  # tangent stiffness dT/dtheta against the twist, from a test or FEA
# deflection_rad     = [0.0,    0.05,   0.10,    0.15]
# tangent_nm_per_rad = [4000.0, 8800.0, 10600.0, 11000.0]

# the contact patch: LuGre bristles (rarely measured: `rigreplay fit` says what they move)
patch_length_m = 0.2          # contact patch length L [m]
kappa_rule = "uniform"        # the patch's load distribution ("uniform": kappa from L)
sigma0_per_m = 623.0          # bristle stiffness sigma_0 [1/m]
sigma1_s_per_m = 1.72         # bristle damping sigma_1 [s/m]
sigma2_s_per_m = 0.0          # viscous friction sigma_2 [s/m]

# the Stribeck curve g(v) = mu_c + (mu_s - mu_c) exp(-|v / v_s|^alpha) (fitted by `rigreplay fit`)
mu_s = 1.0                    # static friction coefficient
mu_c = 0.6                    # Coulomb (sliding) friction coefficient
vs_mps = 10.0                 # Stribeck speed v_s [m/s]
alpha = 0.75                  # Stribeck exponent
'''

RIG = '''\
# A rig file for rigreplay (docs/model.md): the dynamometer and the tire's suspension on it. Start
# values: the paper's dynamometer.
name = "my_rig"              # how the outputs name this rig
suspension = "compliant"      # "compliant": the hub on a torsional spring (5-state model);
                              # "rigid": the hub held (3-state model)
kst_nm_per_rad = 9400.0       # the suspension's torsional stiffness K_ST [N m/rad] (compliant only)
cst_nms_per_rad = 9.0         # the suspension's torsional damping C_ST [N m s/rad] (compliant only)
jw_kgm2 = 0.2                 # the hub's (wheel's) moment of inertia J_w [kg m^2]
drum_mass_kg = 400.0          # the drum's equivalent mass M [kg] = its inertia / its radius^2: the
                              # drum's deceleration gives mu F_z / M, so an M off by x % moves the
                              # fitted mu by x % (`rigreplay analyze` warns: model_friction)
normal_load_n = 2100.0        # nominal normal load F_z [N] (the log's load cell is used where mapped)
'''

TEMPLATES = {"tire": TIRE, "rig": RIG}
