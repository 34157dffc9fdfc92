"""Imitation from demonstrations: the demo files, the reward shapes, the WDAIL critic and the GAIL
discriminator (with the double backprop of the gradient penalty), Algorithm 1, BC and the experts."""
