"""Reproduction of the paper's analysis results (section 3 and 5): the sensor describing
function (Fig. 4), the closed-loop margin gain, the numerical Bode diagram (Fig. 7) and the
controller comparison (Fig. 6). Plain numpy on the core simulator; plots in ``plots``.
"""
