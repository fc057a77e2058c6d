"""JSBSim aircraft as the truth (issue 18): a JSBSim flight dynamics model flown with the project's
sensor model, autopilot and scenario events (truth.py), JSBSim's own trim with a Newton fallback
(trim.py), and what is read from and written to the model (definition.py: the scaled copy of its
XML; forces.py: the sensor values and aerodynamic coefficients of one step).

Needs the `jsbsim` package (the test extra); nothing here is imported by the RCAM path."""
