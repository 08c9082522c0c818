"""A supervised video question-answering baseline in the spirit of C3D (the ECL paper's
Table 3): a 2-D CNN per exploration frame, temporal convolution and pooling, the
question's MiniLM sentence embedding, and heads for yes / no and 0 / 1 / 2 / 3+.

It is *supervised*: trained with the simulator's answers to questions about the train
split's scenes, on the same fixed exploration (:mod:`ecl_sim.exploration`) it is
evaluated on. It imports ``ecl_sim`` and ``ecl_agent.language_model`` only.
"""
