"""Evaluation: CLIPT's sanity checks (``clipt``); on BabyAI the goal-misgeneralization test
(``gmg``) under a declared confound (``confound``), its scripted baselines (``baselines``) and the
perception probe (``probe``); on the tabletop single-task success (``tabletop``) and CALVIN's
long-horizon chains (``chains``). Policies come from their checkpoints through
``nlgoals.models.registry`` and are driven through its ``Policy`` interface."""
