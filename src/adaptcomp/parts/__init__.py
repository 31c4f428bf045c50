"""The parts of a loop, each stating its own equations: the plant and its truth (friction models), the
control, the reference and the reference model, the compensator's model, and the sampled-data parts
(``Sampled``, ``Sensors``, ``Actuator``) with their common protocol (``part``) and the stiffness checks.
"""
