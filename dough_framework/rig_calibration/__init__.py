"""Camera-to-robot calibration of the rig (``dough calibrate-rig``).

:mod:`~dough_framework.rig_calibration.board` is the ChArUco board the arm holds and
its detection; :mod:`~dough_framework.rig_calibration.hand_eye` the poses to visit,
the eye-to-hand solve, the plate fit, the residuals and what gets written. Pure
functions on arrays: the command moves the arm and captures the frames.
"""
