"""The Hill muscle as a callback-force actuator inside MuJoCo (rigs, protocols, videos)."""
