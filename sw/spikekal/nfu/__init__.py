"""The neuromorphic functional unit (NFU): configuration, golden semantics, latency model."""
