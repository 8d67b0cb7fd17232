# Observer gains of Ahn, Peng & Tseng (2012), Eq. (22): the optimum of Eq. (15) for the
# Table 1 vehicle found by the authors with SQP (iSIGHT).  Gain family of Eq. (16):
# P = diag(p1, 1), l1 = k1 dh1/dx, l2 = k2 dh2/dx, l3 = k3 dh1/dtheta, l4 = k4 dh2/dtheta.
# Keys and bounds: docs/configs.md.
p1: 52.4      # [-] Eq. (22)
k1: 2.5e-9    # [-] Eq. (22)
k2: 2.8e-6    # [-] Eq. (22)
k3: 1.8e-8    # [-] Eq. (22)
k4: 1.9e-4    # [-] Eq. (22)
l1_form: plain  # reading of l1 in Eq. (16); see EQUATIONS.md section 4 (default reading)
