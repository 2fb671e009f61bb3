// The C++ side of the Verilator engine (spikekal.hw.verilator): the SoC model, clocked
// one cycle at a time, with the host device's streams, the run limits and the commit
// trace. Python loads the program, calls sk_run in chunks and drains the buffers; it
// turns the halting record into the outcome (spikekal.hw.verilator.model).
//
// soc_view.h is generated from the Python sources (export.py): the retirement record's
// field offsets, the commit-trace row layout, the RAM.
// Every cycle mirrors spikekal.hw.pysim_engine.run: sample the outputs during the
// cycle, then the clock edge that ends it.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "verilated.h"
#include "soc_view.h"
#include SK_MODEL_HEADER
#include SK_ROOT_HEADER
#if SK_WAVEFORM == 1
#include "verilated_vcd_c.h"
using Waveform = VerilatedVcdC;
#elif SK_WAVEFORM == 2
#include "verilated_fst_c.h"
using Waveform = VerilatedFstC;
#endif

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "trace rows are little-endian");

namespace {

// Bits [offset, offset + width) of a wide value stored as 32-bit words (width <= 64).
inline uint64_t bits(const uint32_t* words, sk::Field f) {
    uint64_t value = 0;
    unsigned got = 0;
    while (got < f.width) {
        unsigned at = f.offset + got, shift = at % 32, take = 32 - shift;
        if (take > f.width - got) take = f.width - got;
        uint64_t chunk = (words[at / 32] >> shift) & ((uint64_t(1) << take) - 1);
        value |= chunk << got;
        got += take;
    }
    return value;
}

// Text output without printf (which cost a third of a traced run).
struct Line {
    char text[96];
    int n = 0;
    void put(const char* s) { while (*s) text[n++] = *s++; }
    void hex(uint32_t value, int digits) {  // 0x and at least ``digits`` hex digits
        while (digits < 8 && value >> (4 * digits)) digits++;
        text[n++] = '0';
        text[n++] = 'x';
        for (int i = digits - 1; i >= 0; i--) text[n++] = "0123456789abcdef"[(value >> (4 * i)) & 15];
    }
    void dec(uint32_t value) {
        char digits[10];
        int k = 0;
        do digits[k++] = char('0' + value % 10); while (value /= 10);
        while (k) text[n++] = digits[--k];
    }
};

// The Spike --log-commits line of a row (spikekal.trace.format_row).
void format_row(std::string& out, const sk::Row& r) {
    Line line;
    line.put("core   0: 3 ");
    line.hex(r.pc, 8);
    line.put(" (");
    line.hex(r.insn, 8);
    line.put(")");
    if (r.rd) {
        line.put(" x");
        line.dec(r.rd);
        if (r.rd < 10) line.put(" ");  // the register number is left-aligned in 2 columns
        line.put(" ");
        line.hex(r.rd_value, 8);
    }
    if (r.mem == sk::MEM_LOAD || r.mem == sk::MEM_STORE) {
        line.put(" mem ");
        line.hex(r.mem_addr, 8);
    }
    if (r.mem == sk::MEM_STORE) {
        line.put(" ");
        line.hex(r.mem_data, 2 * r.mem_size);
    }
    if (r.nfu) {
        line.put(" nfu ");
        line.dec(r.nfu_latency);
    }
    line.text[line.n++] = '\n';
    out.append(line.text, line.n);
}

}  // namespace

enum State : int { RUNNING = 0, HALTED = 1, STOPPED = 2 };
enum Want : int { WANT_ROWS = 1, WANT_TEXT = 2 };

struct Sim {
    VerilatedContext context;
    SK_MODEL* top;
#ifdef SK_WAVEFORM
    Waveform* wave = nullptr;
#endif
    uint64_t cycle = 0;     // the cycle whose outputs are sampled next
    uint64_t instret = 0;   // retired records without a trap
    int state = RUNNING;
    uint64_t record_cycle = 0;
    uint32_t record[sk::RETIRE_WORDS] = {};  // the halting or stopped record
    std::string console, text;
    std::vector<uint32_t> host_trace;
    std::vector<sk::Row> rows;

    void dump() {
#ifdef SK_WAVEFORM
        if (wave) wave->dump(context.time());
#endif
        context.timeInc(1);
    }
};

// What Python reads back: counters, the final record, and the buffers since the last clear.
struct Status {
    uint64_t cycle, instret, record_cycle;
    int32_t state;
    uint32_t record[sk::RETIRE_WORDS];
    const char* console;
    uint64_t console_len;
    const uint32_t* host_trace;
    uint64_t host_trace_len;
    const sk::Row* rows;
    uint64_t rows_len;
    const char* text;
    uint64_t text_len;
};

extern "C" {

__attribute__((visibility("default"))) unsigned sk_retire_words() { return sk::RETIRE_WORDS; }
__attribute__((visibility("default"))) unsigned sk_row_size() { return sizeof(sk::Row); }
__attribute__((visibility("default"))) unsigned sk_ram_words() { return sk::RAM_WORDS; }

// A model with the RAM image ``words`` (sk::RAM_WORDS of them) and the reset pc
// ``entry``; ``waveform`` (or null) is the VCD/FST file to write when built with one.
__attribute__((visibility("default"))) Sim* sk_create(const uint32_t* words, uint32_t entry,
                                                      const char* waveform) {
    Sim* sim = new Sim;
    sim->context.commandArgs(0, (const char**)nullptr);
#ifdef SK_WAVEFORM
    if (waveform) sim->context.traceEverOn(true);
#else
    (void)waveform;
#endif
    sim->top = new SK_MODEL(&sim->context, "soc");
#ifdef SK_WAVEFORM
    if (waveform) {
        sim->wave = new Waveform;
        sim->top->trace(sim->wave, 99);
        sim->wave->open(waveform);
    }
#endif
    SK_MODEL& top = *sim->top;
    top.clk = 0;
    top.eval();  // runs the initial blocks (the RAM's zero fill), then the program goes in
    auto& ram = SK_RAM(top.rootp);
    for (unsigned i = 0; i < sk::RAM_WORDS; i++) ram[i] = words[i];
    SK_ENTRY(top.rootp) = entry;
    top.eval();
    sim->dump();
    return sim;
}

__attribute__((visibility("default"))) void sk_destroy(Sim* sim) {
#ifdef SK_WAVEFORM
    if (sim->wave) {
        sim->wave->close();
        delete sim->wave;
    }
#endif
    sim->top->final();
    delete sim->top;
    delete sim;
}

// Run until a halt, a limit, ``budget`` cycles or a console newline. Limits as the
// pysim engine's stop(): a record whose ``order`` is at least ``max_insns`` or which
// started at or after ``max_cycles`` is not executed (state STOPPED).
__attribute__((visibility("default"))) int sk_run(Sim* sim, uint64_t budget, uint64_t max_insns,
                                                  uint64_t max_cycles, int want) {
    SK_MODEL& top = *sim->top;
    const uint64_t end = sim->cycle + budget;
    while (sim->state == RUNNING && sim->cycle < end) {
        const uint32_t* raw = top.retire.data();
        bool halting = false;
        if (raw[0] & 1) {  // retire.valid is bit 0
            uint64_t wait = bits(raw, sk::retire::unit_wait);
            uint64_t start = sim->cycle - 1 - sk::PIPELINE_FILL - wait;
            bool trap = bits(raw, sk::retire::trap);
            if (bits(raw, sk::retire::order) >= max_insns || start >= max_cycles) {
                sim->state = STOPPED;
                sim->record_cycle = sim->cycle;
                std::memcpy(sim->record, raw, sizeof sim->record);
                break;
            }
            halting = bits(raw, sk::retire::halt) != sk::HALT_NONE;
            if (halting) {
                sim->record_cycle = sim->cycle;
                std::memcpy(sim->record, raw, sizeof sim->record);
            }
            if (!trap && want) {
                sk::Row r{};
                r.pc = bits(raw, sk::retire::pc);
                r.insn = bits(raw, sk::retire::insn);
                r.rd = bits(raw, sk::retire::rd_addr);
                r.rd_value = bits(raw, sk::retire::rd_wdata);
                unsigned wmask = bits(raw, sk::retire::mem_wmask);
                unsigned rmask = bits(raw, sk::retire::mem_rmask);
                if (wmask || rmask) {
                    r.mem = wmask ? sk::MEM_STORE : sk::MEM_LOAD;
                    r.mem_addr = bits(raw, sk::retire::mem_addr);
                    r.mem_size = __builtin_popcount(wmask ? wmask : rmask);
                    r.mem_data = wmask ? bits(raw, sk::retire::mem_wdata) : 0;
                }
                r.nfu = bits(raw, sk::retire::nfu);
                r.nfu_latency = r.nfu ? wait : 0;
                r.cycle = start;
                if (want & WANT_ROWS) sim->rows.push_back(r);
                if (want & WANT_TEXT) format_row(sim->text, r);
            }
            sim->instret += !trap;
        }
        bool newline = false;
        if (top.console_valid) {
            sim->console.push_back(char(top.console_data));
            newline = top.console_data == '\n';
        }
        if (top.trace_valid) sim->host_trace.push_back(top.trace_data);
        sim->cycle++;
        top.clk = 1;
        top.eval();
        sim->dump();
        top.clk = 0;
        top.eval();
        sim->dump();
        if (halting) sim->state = HALTED;
        if (newline) break;
    }
    return sim->state;
}

__attribute__((visibility("default"))) void sk_status(Sim* sim, Status* s) {
    s->cycle = sim->cycle;
    s->instret = sim->instret;
    s->record_cycle = sim->record_cycle;
    s->state = sim->state;
    std::memcpy(s->record, sim->record, sizeof sim->record);
    s->console = sim->console.data();
    s->console_len = sim->console.size();
    s->host_trace = sim->host_trace.data();
    s->host_trace_len = sim->host_trace.size();
    s->rows = sim->rows.data();
    s->rows_len = sim->rows.size();
    s->text = sim->text.data();
    s->text_len = sim->text.size();
}

// Empty the console, row and text buffers (Python has copied them); the host trace stays.
__attribute__((visibility("default"))) void sk_clear(Sim* sim) {
    sim->console.clear();
    sim->rows.clear();
    sim->text.clear();
}

}  // extern "C"
