"""The look-ahead planner: a model-predictive policy on the calibrated dough model.

``estimate`` turns an observation into a height field on the plate grid, ``model``
rolls candidate strokes on copies of it with the simulator's own dough physics,
``candidates`` proposes the strokes, ``adapt`` refits the model's flow stress on the
rolls seen so far and ``search`` picks the plan (one step, then a beam of the best k).
Nothing here touches the simulated world: only what a real rig would see.
"""
