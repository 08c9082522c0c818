"""Behaviour cloning on ``ecl generate`` demonstrations.

``et`` is an Episodic-Transformer-style policy (Pashevich et al., ICCV 2021): one
causal transformer over the instruction's frozen MiniLM token states, the frames seen so
far (a small CNN trained from scratch) and the actions taken so far; it predicts the next
low-level action and, for an interaction, a point on the frame whose colour region is the
mask. ``seq2seq`` is ALFRED's Seq2Seq (Shridhar et al., CVPR 2020) in small: a BiLSTM
over the same token states, an LSTM decoder over the frames and past actions that reads
the instruction by attention, the same two heads and a progress monitor. Modules:
:mod:`.config` (``BCConfig``), :mod:`.demos` (demonstrations as arrays), :mod:`.language`
(instruction tokens), :mod:`.frame_encoder` (the CNN both share), :mod:`.model` (E.T.'s
network, ``build_policy``), :mod:`.seq2seq` (Seq2Seq's network), :mod:`.masks`
(point -> pixel mask), :mod:`.checkpoint`, :mod:`.train`, :mod:`.agent`.
"""
