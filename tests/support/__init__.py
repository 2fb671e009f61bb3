"""Code the test modules share (no test module imports another).

| module | what |
|---|---|
| ``bits`` | 32-bit register values read as signed numbers |
| ``gnu`` | the RISC-V GNU toolchain: assemble, link, objcopy, build C firmware |
| ``tools`` | external tools looked up once (the fixtures in tests/conftest.py use them) |
| ``core_asm`` | assemble a snippet and run it on the SoC under pysim |
| ``soc_cases`` | programs, halts and engine cases shared by the pysim and Verilator tests |
| ``isa_suite`` | the self-checking ISA suite generator |
| ``random_programs`` | seeded random programs that terminate |
| ``verilator_runs`` | whole runs on the ISS and on Verilator, compared |
| ``fuzzing`` | budgets, settings and end checks of the fuzz targets |
"""
