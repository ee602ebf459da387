"""What mocdqn reads and writes: atomic files, checkpoints (JSON + safetensors, never pickle),
training logs and figures."""
