// baselines/: BC, BC-RNN, Residual, IBC, Diffusion.
