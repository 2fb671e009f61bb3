"""The network-to-firmware compiler (issue 10): Spike-Kal as RV32IM + Xnfu firmware."""
