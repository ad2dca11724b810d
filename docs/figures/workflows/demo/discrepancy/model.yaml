# hydrodrive discrepancy: added effects: deadzone, backlash
# held-out fit 55.32 % -> 91.43 %
K: 0.162289
a: 0.750998
backlash: 0.744506
delay: 0.1
k_noise: 0.0411
deadzone: 0.080533
