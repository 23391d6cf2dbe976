"""The Unitree G1's whole-body step: clikqp's weighted and hierarchical QPs against pink on the
same problem (feet held, centre of mass, hand on a circle, posture, joint limits; see
benchmarks/README.md)."""
