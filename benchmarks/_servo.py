"""The LuGre servo on a 4096-count encoder at 1 kHz (|u| <= 2), the drive of issues 27 and 28, for the benchmarks.

``servo(sensors, extra)``: its scenario text, with these [sensors] lines and ``extra`` lines in [actuator].
(The tests have their own, ``tests/_helpers.lugre_servo``: a benchmark does not import the tests.)
"""

import math

Q4096 = 2 * math.pi / 4096  # the quantum of a 4096-count encoder on x1 [rad]

TEXT = """
name = "encoder-servo"
[plant]
order = 2
forces = ["0.1*x1"]
x0 = [0.5, 0.0]
[plant.friction]
model = "lugre"
sigma0 = 1e4
sigma1 = 100.0
sigma2 = 0.3
Fc = 0.3
Fs = 0.45
vs = 0.01
[model]
basis = ["sign(x2)", "x1", "x2"]
nominal = [0.3, 0.1, 0.3]
[reference]
x1d = "cos(t)"
[control]
gains = [10.0, 5.0]
[simulation]
t_end = 3.0
[controller]
ts = 0.001
substeps = 25
[actuator]
u_max = 2.0
@ACTUATOR@
[sensors]
quantize = {x1 = @Q@}
@SENSORS@
[[laws]]
law = "sg"
label = "proposed"
gamma = 120.0
[[laws]]
law = "huang"
label = "Huang"
q = "1"
"""


def servo(sensors: str, actuator: str = "") -> str:
    """The servo's scenario text with these [sensors] lines (the velocity estimator) and [actuator] lines."""
    return TEXT.replace("@Q@", repr(Q4096)).replace("@SENSORS@", sensors).replace("@ACTUATOR@", actuator)
