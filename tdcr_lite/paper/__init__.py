"""The paper's reproduction: the shipped configuration (`config`), Table I and Fig. 2 (`table1`), how the shipped
choices were made (`tuning`), Fig. 3-5 (`sweeps`), the surrogate's numbers (`surrogate_report`), the baseline's
self-excited oscillation (`setpoint`) and the main job (`reproduce`). Built on the method (`tdcr_lite`), which
never imports it."""
