# The Eq. 22 gains scaled by 10 (p1 unchanged). EQUATIONS.md section 4: about 0.5 s /
# 1.8 s settling noise-free instead of 3.6 s / 6 s, at the price of more noise. With the
# estimator's excitation gate (lateral_alpha_bar_min, docs/estimator.md) they give the
# best steady-state error and delay on the project's scenarios (docs/estimator.md).
p1: 52.4
k1: 2.5e-8
k2: 2.8e-5
k3: 1.8e-7
k4: 1.9e-3
l1_form: plain
