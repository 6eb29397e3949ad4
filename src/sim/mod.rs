//! Rapier simulation of the quadruped on wedge terrain (feature `sim`; see the simulator issue).
