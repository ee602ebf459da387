"""Learning MO-CDQN: hyper-parameters, the return-distribution network, replay, Bellman targets,
the agent (ESR action selection over its learned distributions) and the training loop."""
