"""Behaviour cloning on ``ecl generate`` demonstrations.

``et`` is an Episodic-Transformer-style policy (Pashevich et al., ICCV 2021): one
causal transformer over the instruction's frozen MiniLM token states, the frames seen so
far (a small CNN trained from scratch) and the actions taken so far; it predicts the next
low-level action and, for an interaction, a point on the frame whose colour region is the
mask. Modules: :mod:`.config` (``BCConfig``), :mod:`.demos` (demonstrations as arrays),
:mod:`.language` (instruction tokens), :mod:`.model` (the network), :mod:`.masks`
(point -> pixel mask), :mod:`.checkpoint`, :mod:`.train`, :mod:`.agent`.
"""
