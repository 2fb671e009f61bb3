"""The RV32IM core: decoder (from the ISA table), divider, three-stage pipeline."""
