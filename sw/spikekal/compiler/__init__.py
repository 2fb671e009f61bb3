"""From the network configuration and the scenario's model to firmware: the fixed-point
program as RV32IM + Xnfu assembly (``codegen``), linked with the observations
(``firmware``); ``nfu_soft`` computes the NFU instructions in plain RV32IM."""
