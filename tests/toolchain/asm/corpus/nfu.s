# Every neuromorphic (NFU) instruction by mnemonic; GNU gets the .insn spelling.
    .text
    .globl _start
_start:
    nfu.tick      a0, a1, a2
    nfu.tick      t0, t1, t2
    nfu.prop      t1, t2
    nfu.prop      x12, s11
    nfu.elig      x12
    nfu.elig      a1
    nfu.reward    a1, a2
    nfu.reward    t1, t2
    nfu.inject    t1, t2
    nfu.inject    x12, s11
    nfu.clear     x12, s11
    nfu.clear     a1, a2
    nfu.get.v     a0, a1
    nfu.get.v     t0, t1
    nfu.set.v     t1, t2
    nfu.set.v     x12, s11
    nfu.get.i     s1, x12
    nfu.get.i     a0, a1
    nfu.set.i     a1, a2
    nfu.set.i     t1, t2
    nfu.get.tr    t0, t1
    nfu.get.tr    s1, x12
    nfu.set.tr    x12, s11
    nfu.set.tr    a1, a2
    nfu.get.dec   a0, a1
    nfu.get.dec   t0, t1
    nfu.set.dec   t1, t2
    nfu.set.dec   x12, s11
    nfu.get.bias  s1, x12
    nfu.get.bias  a0, a1
    nfu.set.bias  a1, a2
    nfu.set.bias  t1, t2
    nfu.get.spk   t0, t1
    nfu.get.spk   s1, x12
    nfu.set.spk   x12, s11
    nfu.set.spk   a1, a2
    nfu.get.cnt   a0, a1
    nfu.get.cnt   t0, t1
    nfu.set.cnt   t1, t2
    nfu.set.cnt   x12, s11
    nfu.get.w     s1, x12
    nfu.get.w     a0, a1
    nfu.set.w     a1, a2
    nfu.set.w     t1, t2
    nfu.get.e     t0, t1
    nfu.get.e     s1, x12
    nfu.set.e     x12, s11
    nfu.set.e     a1, a2
    nfu.cfgr      a0, 0
    nfu.cfgr      t0, 7
    nfu.cfgw      t1, 7
    nfu.cfgw      x12, 2047
    ret
