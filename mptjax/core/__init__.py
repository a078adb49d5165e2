"""Pure JAX core: every function here is jittable and works on padded arrays with masks."""
