"""The learners: tabular Q-learning, Sarsa(lambda) with tile coding, the deep baselines, and the loop that runs one episode. Nothing here knows about run folders."""
