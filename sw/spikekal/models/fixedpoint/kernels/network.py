"""The spiking network on the NFU: its configuration, the coded inputs, the ticks, the
decoder read-out, the learning while the teacher runs (LMS on the decoder constants,
R-STDP from the gain error) and the box around the teacher's last gain."""
from __future__ import annotations

from dataclasses import replace

from spikekal.models.config import NetworkConfig
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.executor import clamp_shift
from spikekal.models.fixedpoint.kernels.base import KernelBase
from spikekal.models.fixedpoint.kernels.formats import ALPHA_RANGE, AMPLITUDE_BITS, alpha_of
from spikekal.models.fixedpoint.linalg import product, sym
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.registers import (LAYER_BASE, LAYER_FIELDS, LAYER_STRIDE, index_of,
                                    register_map)


# the NFU's shift registers: a unit with only these fixed is ``network_nfu(..., "shifts")``
NETWORK_SHIFTS = ("K_V", "K_I", "K_IV", "K_TR", "K_DEC", "K_E", "IN_SHIFT", "E_SHIFT",
                  "LR_SHIFT")
NETWORK_FIXED = ("registers", "shifts", "network")


def network_registers(cfg: NetworkConfig, nfu: NFUConfig) -> dict[str, int]:
    """The NFU's scalar configuration registers as the network sets them (by name, in the
    order the firmware writes them)."""
    w_lo, w_hi = nfu.signed_range(nfu.w_bits)
    return {
        "RESET_MODE": 1, "K_V": cfg.k_mem, "K_I": cfg.k_cur, "K_IV": 0, "K_TR": cfg.k_trace,
        "K_DEC": cfg.k_dec, "K_E": cfg.k_elig, "V_TH": 1 << cfg.q_v, "V_RESET": 0,
        "V_REST": 0, "IN_SHIFT": 0, "A_TR": 1 << cfg.q_tr, "A_DEC": 1 << cfg.q_dec,
        "A_PLUS": int(round(cfg.a_plus * (1 << AMPLITUDE_BITS))),
        "A_MINUS": int(round(cfg.a_minus * (1 << AMPLITUDE_BITS))),
        "E_SHIFT": cfg.q_tr + AMPLITUDE_BITS - cfg.q_e,
        "LR_SHIFT": cfg.q_r + cfg.q_e + cfg.k_lr_w - cfg.q_v,
        "W_MIN": max(w_lo, int(round(cfg.w_min * (1 << cfg.q_v)))),
        "W_MAX": min(w_hi, int(round(cfg.w_max * (1 << cfg.q_v))))}


def network_neurons(cfg: NetworkConfig) -> tuple[int, dict[int, int]]:
    """(n_in, output gain element -> its neuron): the inputs are neurons 0 .. n_in - 1
    (the state inputs, then the bias neuron), the outputs follow them, even elements
    first, then the odd ones."""
    odd = set(cfg.odd_elements)
    outputs = [e for e in cfg.gain_elements if e not in odd] + \
        [e for e in cfg.gain_elements if e in odd]
    n_in = len(cfg.state_inputs) + 1
    return n_in, {el: n_in + k for k, el in enumerate(outputs)}


def network_layers(cfg: NetworkConfig, nfu: NFUConfig) -> list[tuple]:
    """The network's layer descriptors, (layer, pre_base, pre_count, post neurons, w_base)
    (neurons as ``network_neurons`` numbers them): even outputs take the state inputs and
    the bias neuron, odd outputs the state inputs alone; a layer holds at most the NFU's
    syn_cols outputs (one synapse column each), so a network with more has several
    layers over the same inputs, each with its own weight rows."""
    n_in, neuron = network_neurons(cfg)
    odd = set(cfg.odd_elements)
    even_outputs = [e for e in neuron if e not in odd]
    odd_outputs = [e for e in neuron if e in odd]
    cols = nfu.syn_cols
    layers: list[tuple] = []
    w_base = 0
    for outputs, pre_count in ((even_outputs, n_in), (odd_outputs, n_in - 1)):
        for start in range(0, len(outputs), cols):
            posts = [neuron[e] for e in outputs[start:start + cols]]
            layers.append((len(layers), 0, pre_count, posts, w_base))
            w_base += pre_count
    if len(layers) > nfu.layers or w_base > nfu.syn_rows or len(neuron) + n_in > nfu.neurons:
        raise ValueError(f"the network ({n_in} inputs, {len(neuron)} outputs in "
                         f"{len(layers)} layers of at most {cols}, {w_base} weight rows) "
                         f"does not fit the NFU ({nfu.neurons} neurons, {nfu.layers} "
                         f"layers, {nfu.syn_rows} rows)")
    return layers


def network_descriptors(cfg: NetworkConfig, nfu: NFUConfig) -> dict[str, int]:
    """Every layer descriptor field of the NFU as the network sets it (by name; 0 in the
    layers it does not use, their reset value)."""
    values = {f"L{layer}_{field}": 0 for layer in range(nfu.layers) for field in LAYER_FIELDS}
    for layer, pre_base, pre_count, posts, w_base in network_layers(cfg, nfu):
        for field, value in zip(LAYER_FIELDS, (pre_base, pre_count, posts[0], len(posts),
                                               w_base), strict=True):
            values[f"L{layer}_{field}"] = value
    return values


def network_nfu(cfg: NetworkConfig, lanes: int = 1, nfu: NFUConfig = NFUConfig(),
                fixed: str = "registers") -> NFUConfig:
    """The NFU Spike-Kal runs on: ``nfu`` at ``lanes`` with what the network sets once and
    never changes fixed at elaboration (``NETWORK_FIXED``): ``"registers"``, every scalar
    register of ``network_registers`` (from the network's constants: the same for every
    built-in scenario); ``"shifts"``, its shifts only; ``"network"``, the registers and this
    network's layer descriptors (``network_descriptors``): a unit for this network alone."""
    registers = network_registers(cfg, nfu)
    values = {name: registers[name] for name in NETWORK_SHIFTS} if fixed == "shifts" \
        else registers
    if fixed == "network":
        values = {**values, **network_descriptors(cfg, nfu)}
    return replace(nfu, lanes=lanes, fixed=tuple(values.items()))


class Network(KernelBase):
    """The network's part of the program."""

    # ---- the network -------------------------------------------------------------------
    def _network_state(self):
        cfg = self.cfg
        odd = set(cfg.odd_elements)
        self.out_even = [e for e in self.elements if e not in odd]
        self.out_odd = [e for e in self.elements if e in odd]
        self.n_in, self.neuron = network_neurons(cfg)
        self.outputs = list(self.neuron)                        # neuron order: even, then odd
        self.bias_neuron = self.n_in - 1
        self.c = {el: self.var(f"c[{el}]", "gain") for el in self.outputs}
        self.knet = {el: self.var(f"knet[{el}]", "gain") for el in self.outputs}
        self.dec = {el: self.var(f"dec[{el}]", "nfu.dec") for el in self.outputs}
        sizes = dict(zip(self.elements, cfg.gain_scale or (1.0,) * len(self.elements), strict=True))
        self.neg_alpha = {el: self.var(f"neg_alpha[{el}]", "integer",
                                       0 if el in odd else -alpha_of(sizes[el]))
                          for el in self.outputs}
        self.sumsq = {el: self.var(f"sumsq[{el}]", "gain.squares") for el in self.out_odd}
        self.a_on = self.var("a_on", "integer")
        self.sigma = self.var("sigma", "integer", 1)
        self.lo = {el: self.var(f"box_lo[{el}]", "gain") for el in self.outputs}
        self.hi = {el: self.var(f"box_hi[{el}]", "gain") for el in self.outputs}

    def _parity(self, el):
        return self.sigma if el in self.cfg.odd_elements else 1

    def layers(self):
        """The network's layer descriptors (``network_layers``)."""
        return network_layers(self.cfg, self.nfu)

    def _network_init(self):
        """Configure the NFU, write the initial weights and the bias neuron's drive."""
        cfg, b, nfu = self.cfg, self.b, self.nfu
        registers = network_registers(cfg, nfu)
        ranges = {r.name: (r.lo, r.hi) for r in register_map(nfu).values()}
        for name, value in registers.items():
            _check_fits(f"register {name}", value, ranges[name])
            b.nfu("nfu.cfgw", None, value, imm=index_of(name))
        for layer, pre_base, pre_count, posts, w_base in self.layers():
            base = LAYER_BASE + LAYER_STRIDE * layer
            for k, value in enumerate((pre_base, pre_count, posts[0], len(posts), w_base)):
                b.nfu("nfu.cfgw", None, value, imm=base + k)
            for i in range(pre_count):
                w = cfg.w_bias if i == self.bias_neuron else cfg.w_init
                # a weight starts within the bounds nfu.reward keeps it in (W_MIN, W_MAX)
                w_start = min(max(int(round(w * (1 << cfg.q_v))), registers["W_MIN"]),
                              registers["W_MAX"])
                for col in range(len(posts)):
                    b.nfu("nfu.set.w", None, (w_base + i) * nfu.syn_cols + col, w_start)
        bias = int(round(cfg.bias_drive * (1 << cfg.q_v)))
        for what, drive in (("bias drive", bias), ("largest drive", self._drive_max())):
            _check_fits(what, drive, nfu.signed_range(nfu.bias_bits))
        b.nfu("nfu.inject", None, self.bias_neuron, bias)

    def _drive_max(self) -> int:
        """The largest drive of a state input, in the NFU's V format."""
        return int(round(self.cfg.drive_max * (1 << self.cfg.q_v)))

    def _network_step(self, training):
        """Inject the coded prior, T ticks, the decoder traces and the network's part of K."""
        cfg, b = self.cfg, self.b
        b.mark("network_begin")
        dmax = self._drive_max()
        for k, c in enumerate(cfg.state_inputs):
            magnitude = b.abs(self.var(f"abs_xh[{c}]", "state"), self.xh[c])
            drive = self.mat(product(magnitude, cfg.drive_max / cfg.input_range[k]),
                             f"drive[{k}]", "nfu.v")
            b.clamp(drive, drive, 0, dmax)
            b.nfu("nfu.inject", None, k, drive)
        if cfg.parity_state >= 0:
            negative = self.flag("x_negative", self.xh[cfg.parity_state], "lt", 0)
            b.select(self.sigma, negative, -1, 1)
        mask = self.var("mask", "integer")
        layers = self.layers()
        for learning in (True, False):        # unrolled twice: with eligibility and without
            with (b.when(training) if learning else b.otherwise()):
                for _ in range(cfg.ticks):
                    b.nfu("nfu.tick", mask, 0, self.n_in + len(self.outputs))
                    for layer, *_ in layers:
                        b.nfu("nfu.prop", None, layer, mask)
                    if learning:
                        for layer, *_ in layers:
                            b.nfu("nfu.elig", None, layer)
        for el in self.outputs:
            b.nfu("nfu.get.dec", self.dec[el], self.neuron[el])
        b.mark("network_end")
        self._network_part()

    def _network_part(self):
        """knet_j = a_j dec_j 2^-k_dec in the gain's format (0 until the slopes are set).
        An even element's read-out exponent never changes, so its shift is a constant."""
        shift = self.cfg.q_dec + self.cfg.k_dec - self.cfg.q_k
        for el in self.outputs:
            terms = [(self.dec[el], self.a_on)]
            if el in self.out_odd:
                self.b.dot(self.knet[el], terms, shift, shift_var=self.neg_alpha[el])
            else:
                fixed = shift + self.p.values[self.neg_alpha[el].index]
                self.b.dot(self.knet[el], terms, clamp_shift(fixed))

    def _apply_network_gain(self, e):
        """After the teacher: K_j = p_j clamp(knet_j + c_j, box), then the posterior."""
        b, m = self.b, self.m
        for el in self.outputs:
            kp = b.add(self.var(f"kp[{el}]", "gain"), self.knet[el], self.c[el])
            K = self.K[el // m][el % m]
            if self._parity(el) == 1:
                b.clamp(K, kp, self.lo[el], self.hi[el])
            else:
                b.clamp(kp, kp, self.lo[el], self.hi[el])
                b.dot(K, [(kp, self._parity(el))])
        for i in range(self.n):
            f = sym(self.xh[i])
            for j in range(m):
                f = f + product(self.K[i][j], e[j])
            self.mat.assign(f, self.x[i])

    def _learn(self):
        """LMS on the decoder constants, the slopes once n_settle is reached, R-STDP from
        the gain error."""
        cfg, b, m = self.cfg, self.b, self.m
        err = {}
        for el in self.outputs:
            err[el] = b.dot(self.var(f"err[{el}]", "gain"),
                            [(self.K[el // m][el % m], self._parity(el)),
                             (self.knet[el], 1, -1), (self.c[el], 1, -1)])
        with b.when(self.flag("settling", self.t, "lt", cfg.n_settle)):
            for el in self.out_even:
                b.dot(self.c[el], [(err[el], 1)], cfg.k_lr_settle, base=self.c[el])
            for el in self.out_odd:
                half = b.scale(self.var(f"k_half[{el}]", "integer"), self.K[el // m][el % m],
                               cfg.q_k - cfg.q_sq // 2)
                b.dot(self.sumsq[el], [(half, half)], 0, base=self.sumsq[el])
        with b.otherwise():
            # the first observed step from n_settle on (a missed frame at n_settle waits)
            with b.when(self.flag("settle_ends", self.a_on, "eq", 0)):
                self._set_slopes()
            for el in self.out_even:
                b.dot(self.c[el], [(err[el], 1)], cfg.k_lr_c, base=self.c[el])
            lo, hi = self.nfu.signed_range(self.nfu.reward_bits)
            for layer, _, _, posts, _ in self.layers():
                for col, neuron in enumerate(posts):
                    el = self.outputs[neuron - self.n_in]
                    reward = b.scale(self.var(f"reward[{el}]", "nfu.reward"), err[el],
                                     cfg.q_k - cfg.q_r - cfg.k_reward)
                    b.clamp(reward, reward, lo, hi)
                    b.nfu("nfu.reward", None, (col << 8) | layer, reward)

    def _set_slopes(self):
        """An odd element's exponent: the smallest alpha with 2^alpha >= 2 RMS(K*), i.e.
        n_settle 4^alpha >= 4 sum K*^2, counted over the thresholds; then the network's
        part, the even constants keeping K unchanged."""
        cfg, b = self.cfg, self.b
        for el in self.out_odd:
            count = self.var(f"alpha_count[{el}]", "integer")
            b.copy(count, 0)
            for alpha in range(*ALPHA_RANGE):
                threshold = cfg.n_settle * 4.0 ** alpha * 2.0 ** cfg.q_sq / 4
                if threshold >= ir.INT32_MAX:
                    break
                above = self.flag(f"alpha_above[{el}][{alpha}]", self.sumsq[el], "gt",
                                  int(threshold))
                b.add(count, count, above)
            b.dot(self.neg_alpha[el], [(count, 1, -1), (-ALPHA_RANGE[0], 1)])
        b.copy(self.a_on, 1)
        self._network_part()
        for el in self.out_even:
            b.sub(self.c[el], self.c[el], self.knet[el])

    def _set_box(self):
        """The box around the teacher's last gain (``_box``)."""
        b, m = self.b, self.m
        for el in self.outputs:
            kp = b.dot(self.var(f"box_k[{el}]", "gain"),
                       [(self.K[el // m][el % m], self._parity(el))])
            self._box(el, kp, self.lo[el], self.hi[el])

    def _box(self, el, kp, lo, hi):
        """lo, hi = the box [K/8, 8 K] around the gain kp (parity frame; an odd element's
        starts at 0, a measured element's top is at most 1)."""
        cfg, b = self.cfg, self.b
        small = b.scale(self.var(f"box_small[{el}]", "gain"), kp, cfg.k_box)
        big = b.scale(self.var(f"box_big[{el}]", "gain"), kp, -cfg.k_box)
        positive = self.flag(f"box_pos[{el}]", kp, "ge", 0)
        b.select(hi, positive, big, small)
        if el in cfg.odd_elements:
            b.copy(lo, 0)
        else:
            b.select(lo, positive, small, big)
        if el in cfg.measured_elements:      # lo <= kp <= 1 (the teacher's gain)
            b.clamp(hi, hi, lo, self.word(1.0, "gain", "a measured element's box top"))

    # ---- the end -----------------------------------------------------------------------
    def _final(self):
        """Emit the learnt state: every weight of every layer, the decoder constants and
        the read-out exponents (negated)."""
        b, nfu = self.b, self.nfu
        w = self.var("w_read", "nfu.v")
        for _, _, pre_count, posts, w_base in self.layers():
            for i in range(pre_count):
                for col in range(len(posts)):
                    b.nfu("nfu.get.w", w, (w_base + i) * nfu.syn_cols + col)
                    b.emit(w)
        for el in self.outputs:
            b.emit(self.c[el])
            b.emit(self.neg_alpha[el])


def _check_fits(what: str, value: int, bounds: tuple[int, int]) -> None:
    """A value the program gives the NFU must fit the field that holds it at the NFU's
    widths (a write would clamp it, and the network would not be the one configured)."""
    lo, hi = bounds
    if not lo <= value <= hi:
        raise ir.RangeError(f"the NFU's {what} = {value} does not fit its field [{lo}, {hi}] at "
                         "these widths (change the q_* format or the NFU width)")
