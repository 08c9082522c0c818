"""End-to-end baselines trained on the demonstrations, evaluated through the same harness
as ECL (:mod:`ecl_sim.evaluation`). They share no ECL module except the bundled MiniLM
(:mod:`ecl_agent.language_model`)."""
