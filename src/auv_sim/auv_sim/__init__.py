"""REMUS 100 simulator: the plant core (:mod:`auv_sim.plant`) and its lockstep node."""
