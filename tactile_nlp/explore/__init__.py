"""Active exploration: policies that choose the probe's next action, and the closed loop."""
