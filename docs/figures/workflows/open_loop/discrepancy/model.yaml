# hydrodrive discrepancy: added effects: deadzone, backlash
# held-out fit 71.95 % -> 94.78 %
K: 0.16143
a: 0.724254
backlash: 0.716737
delay: 0.1
k_noise: 0.0389
deadzone: 0.079896
