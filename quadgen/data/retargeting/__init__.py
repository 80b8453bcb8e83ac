"""The steps of :func:`quadgen.data.retarget.retarget_take`, one concept per module.

Each step is a plain function over batched tensors (every frame at once, loops only over the
4 legs) that takes the settings it uses as arguments, so :mod:`quadgen.data.retarget` reads as
the numbered method of its docstring:

* :mod:`.dimensions` -- the dog's measured dimensions, the robot's leg roots and the scale (step 2);
* :mod:`.trunk` -- heading turn, trunk centre and orientation (steps 1 and 3);
* :mod:`.toes` -- toe targets at the robot's leg roots and the ground shift (steps 4 and 5);
* :mod:`.contacts` -- contact detection and pinning with blended swing frames (step 6);
* :mod:`.leg_ik` -- the leg IK and the root lift that keeps toes above the ground (step 7);
* :mod:`.joints` -- contact-keeping joint smoothing and the limit clamp (step 8);
* :mod:`.quality` -- the quality numbers measured on the final clip;
* :mod:`.comparison` -- comparison with the public A1 clips.
"""
