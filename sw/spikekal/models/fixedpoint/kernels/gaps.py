"""Gap classes in the program (``NetworkConfig.gap_classes`` > 1; the float model's
``spikekal.models.snn.gaps``): per class the decoder constants, the teacher's last gain
and the box. Class 0's constants and box are the ones the rest of the program uses
(``c``, ``box_lo``, ``box_hi``); a step after a gap puts them aside, takes its class's
row, and puts them back at its end, so that a step after an observed one costs one
test. The class of a step after g missed frames is the count of the thresholds 2^k - 1
(k = 1 .. classes - 1) that g reaches."""
from __future__ import annotations

from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.kernels.network import Network


class GapClasses(Network):
    """The network's decoder constants per gap class."""

    after_gap: ir.Var                # this step's flag (``_gap_begin``)

    def _network_state(self):
        super()._network_state()
        if self.cfg.gap_classes > 1:
            self._gap_state()

    def _set_slopes(self):
        """The read-out slopes are set: every class's even constants absorb the change as
        class 0's do (c -= knet)."""
        super()._set_slopes()
        for k in range(1, self.cfg.gap_classes):
            for el in self.out_even:
                self.b.sub(self.class_c[k][el], self.class_c[k][el], self.knet[el])

    def _final(self):
        """The learnt state, then the constants of the classes above 0."""
        super()._final()
        for k in range(1, self.cfg.gap_classes):
            for el in self.outputs:
                self.b.emit(self.class_c[k][el])

    def _gap_state(self):
        classes, outputs = self.cfg.gap_classes, self.outputs

        def table(name):
            return [{el: self.var(f"{name}[{k}][{el}]", "gain") for el in outputs}
                    for k in range(classes)]

        self.gap = self.var("gap", "integer")
        # row 0 of the constants and the box: the ones in use
        self.class_c = [self.c] + table("class_c")[1:]
        self.class_lo = [self.lo] + table("class_lo")[1:]
        self.class_hi = [self.hi] + table("class_hi")[1:]
        self.class_last = table("class_last")
        self.class_seen = [self.var(f"class_seen[{k}]", "integer") for k in range(classes)]
        self.saved_c = {el: self.var(f"saved_c[{el}]", "gain") for el in outputs}
        self.saved_lo = {el: self.var(f"saved_lo[{el}]", "gain") for el in outputs}
        self.saved_hi = {el: self.var(f"saved_hi[{el}]", "gain") for el in outputs}

    def _gap_begin(self) -> tuple[ir.Var, list] | None:
        """(after a gap, per class above 0 whether the step is of it), or None with one
        class: at a step after a gap, class 0's constants put aside and the class's taken.
        Every hook below takes what this returns and does nothing with None."""
        if self.cfg.gap_classes == 1:
            return None
        b = self.b
        after_gap = self.after_gap = self.flag("after_gap", self.gap, "ne", 0)
        is_class: list = [None]
        with b.when(after_gap):
            k_class = b.copy(self.var("gap_class", "integer"), 0)
            for k in range(1, self.cfg.gap_classes):
                reached = self.flag(f"gap_reaches[{k}]", self.gap, "ge", (1 << k) - 1)
                b.add(k_class, k_class, reached)
            for k in range(1, self.cfg.gap_classes):
                is_class.append(self.flag(f"gap_is[{k}]", k_class, "eq", k))
            self._swap_in(is_class, self.c, self.saved_c, self.class_c)
        return after_gap, is_class

    def _swap_in(self, is_class, live, saved, rows) -> None:
        b = self.b
        for el in self.outputs:
            b.copy(saved[el], live[el])
        for k in range(1, self.cfg.gap_classes):
            with b.when(is_class[k]):
                for el in self.outputs:
                    b.copy(live[el], rows[k][el])

    def _gap_box_in(self, gaps) -> None:
        """After the teacher, at a step after a gap: the class's box in use."""
        if gaps is None:
            return
        after_gap, is_class = gaps
        with self.b.when(after_gap):
            self._swap_in(is_class, self.lo, self.saved_lo, self.class_lo)
            self._swap_in(is_class, self.hi, self.saved_hi, self.class_hi)

    def _gap_box_out(self, gaps) -> None:
        if gaps is None:
            return
        b = self.b
        with b.when(gaps[0]):
            for el in self.outputs:
                b.copy(self.lo[el], self.saved_lo[el])
                b.copy(self.hi[el], self.saved_hi[el])

    def _gap_end(self, gaps) -> None:
        """The class's constants back into its row, class 0's back in use; gap = 0."""
        if gaps is None:
            return
        after_gap, is_class = gaps
        b = self.b
        with b.when(after_gap):
            for k in range(1, self.cfg.gap_classes):
                with b.when(is_class[k]):
                    for el in self.outputs:
                        b.copy(self.class_c[k][el], self.c[el])
            for el in self.outputs:
                b.copy(self.c[el], self.saved_c[el])
        b.copy(self.gap, 0)

    def _learn_by_class(self, gaps) -> None:
        """A teacher step: class 0's learning (``_learn``), or at a step after a gap its
        class's (``_learn_gap``); then the teacher's gain recorded as its class's last."""
        if gaps is None:
            self._learn()
            return
        after_gap, is_class = gaps
        with self.b.when(after_gap):
            self._learn_gap(is_class)
        with self.b.otherwise():
            self._learn()
        self._record_teacher(after_gap, is_class)

    def _learn_gap(self, is_class) -> None:
        """A teacher step of a class above 0: its constants take the gain error whole at
        the class's first step, 2^-k_lr_gap of it from then on (an odd output has none);
        the network and class 0 learn from class 0's steps."""
        b, m = self.b, self.m
        for k in range(1, self.cfg.gap_classes):
            with b.when(is_class[k]):
                first = self.flag(f"gap_first[{k}]", self.class_seen[k], "eq", 0)
                for el in self.out_even:
                    err = b.dot(self.var(f"gap_err[{el}]", "gain"),
                                [(self.K[el // m][el % m], 1), (self.knet[el], 1, -1),
                                 (self.c[el], 1, -1)])
                    with b.when(first):
                        b.add(self.c[el], self.c[el], err)
                    with b.otherwise():
                        b.dot(self.c[el], [(err, 1)], self.cfg.k_lr_gap, base=self.c[el])

    def _record_teacher(self, after_gap, is_class) -> None:
        """The teacher's gain of this step (parity frame) as its class's last; seen."""
        b = self.b
        with b.when(after_gap):
            for k in range(1, self.cfg.gap_classes):
                with b.when(is_class[k]):
                    self._record_class(k)
        with b.otherwise():
            self._record_class(0)

    def _record_class(self, k: int) -> None:
        b, m = self.b, self.m
        for el in self.outputs:
            b.dot(self.class_last[k][el], [(self.K[el // m][el % m], self._parity(el))])
        b.copy(self.class_seen[k], 1)

    def _finish_classes(self) -> None:
        """The end of the teacher phase: a class without a teacher step takes the nearest
        seen class's constants and last gain (the lower of two as near); every class gets
        the box around its last gain."""
        b, classes = self.b, self.cfg.gap_classes
        for k in range(classes):
            # farthest first, so that the nearest seen source is the last one copied
            sources = sorted((s for s in range(classes) if s != k),
                             key=lambda s: (-abs(s - k), -s))
            with b.when(self.flag(f"gap_unseen[{k}]", self.class_seen[k], "eq", 0)):
                for s in sources:
                    with b.when(self.class_seen[s]):
                        for el in self.outputs:
                            b.copy(self.class_c[k][el], self.class_c[s][el])
                            b.copy(self.class_last[k][el], self.class_last[s][el])
        for k in range(classes):
            for el in self.outputs:
                self._box(el, self.class_last[k][el], self.class_lo[k][el],
                          self.class_hi[k][el])

    def _constant_moved(self, el, step) -> None:
        """The adaptation's step of constant ``el``: every other class's constant takes it
        too, kept in the class's box (the rows above 0, and class 0's put-aside one at a
        step after a gap; the step's own row is stored over afterwards)."""
        if self.cfg.gap_classes == 1:
            return
        for k in range(1, self.cfg.gap_classes):
            self._move(el, self.class_c[k][el], step, self.class_lo[k][el],
                       self.class_hi[k][el])
        with self.b.when(self.after_gap):
            self._move(el, self.saved_c[el], step, self.saved_lo[el], self.saved_hi[el])

    def _move(self, el, row, change, box_lo, box_hi) -> None:
        b = self.b
        b.add(row, row, change)
        lo = b.sub(self.var(f"gap_lo[{el}]", "gain"), box_lo, self.knet[el])
        hi = b.sub(self.var(f"gap_hi[{el}]", "gain"), box_hi, self.knet[el])
        b.clamp(row, row, lo, hi)
