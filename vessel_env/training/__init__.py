"""DDPG training of the path-following agent, assembled from TorchRL parts."""
