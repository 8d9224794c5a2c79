"""The field's capability side by side on either env: Q-learning under three rewards, Sarsa(lambda), DQN and PPO, trained and measured alike.

The same command as ``selfrescue-mj capability``; ``--help`` lists every flag and its default.
"""

from selfrescue_mj.cli import script_main

if __name__ == "__main__":
    script_main("capability", "capability.py")
