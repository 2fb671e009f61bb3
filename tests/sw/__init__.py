"""Tests of the software: ISA table, assembler, ISS, golden NFU, filters, commands."""
