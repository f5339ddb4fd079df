"""The deployment engine: Algorithm 1 for S ships as an event loop in simulated time
(:mod:`.engine`), its placement policies (:mod:`.policies`), its clock (:mod:`.schedule`),
its state (:mod:`.state`), the repair queue (:mod:`.repairs`) and the sensors through which
robots learn about the world (:mod:`.sensors`)."""
