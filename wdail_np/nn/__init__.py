"""The numerical core: layers and activations (f, f', f''), the MLP, losses, the Gaussian, Adam,
and the finite-difference gradient checks. numpy only; knows nothing of environments."""
