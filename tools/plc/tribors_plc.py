#!/usr/bin/python3
"""A PLC stand-in for tribors-cell: runs the smart-camera trigger handshake over Modbus TCP and
prints each result. Used by the demo (tools/demo.sh) and the cell tests; also a worked example of
the register map (config/modbus-registers.md) for integrators.

Handshake per cycle:
  set TRIGGER ENABLE -> wait READY -> set TRIGGER -> wait RESULT VALID with a new result id ->
  read the result -> set RESULT ACK -> wait RESULT VALID to clear -> clear TRIGGER and ACK.

    tribors_plc.py [--host 127.0.0.1] [--port 1502] [--cycles N] [--json] [--word-order high_first]

Exit codes: 0 all cycles done (or the source ended with --until-end), 1 a handshake timed out or
the server misbehaved, 2 bad arguments / cannot connect.
"""
import argparse
import json
import struct
import sys
import time

from pymodbus.client import ModbusTcpClient

# Register map (keep in step with drivers/io/modbus_server.hpp).
HR_CONTROL, HR_JOB = 0, 1
CTL_ENABLE, CTL_TRIGGER, CTL_ACK, CTL_CLEAR = 1, 2, 4, 8
IR_COUNT = 48
ST_READY, ST_TRIGGER_ACK, ST_BUSY, ST_RESULT_VALID = 1, 2, 4, 8
ST_PASS, ST_REJECT, ST_ERROR, ST_ONLINE = 16, 32, 64, 128
RESULT_CODES = {0: "none", 1: "match", 2: "reject", 3: "fault"}
REJECT_REASONS = {0: "none", 1: "no_segments", 2: "no_hypothesis", 3: "not_verified",
                  4: "timeout", 5: "image_size", 6: "too_many_segments", 7: "bad_image",
                  8: "repeated_pattern"}
ERROR_CODES = {0: "none", 1: "camera_timeout", 2: "camera_lost", 3: "camera_config",
               4: "bad_frame", 5: "trigger_overrun", 6: "reload_failed", 7: "source_ended",
               8: "internal", 9: "recording_failed", 10: "gpio_failed"}
ERR_SOURCE_ENDED = 7


class Plc:
    def __init__(self, host, port, word_order, unit):
        self.client = ModbusTcpClient(host, port=port, timeout=2)
        self.high_first = word_order == "high_first"
        self.unit = unit
        if not self.client.connect():
            raise ConnectionError(f"cannot connect to {host}:{port}")

    def read(self):
        r = self.client.read_input_registers(0, IR_COUNT, slave=self.unit)
        if r.isError():
            raise IOError(f"read input registers: {r}")
        return r.registers

    def write_control(self, value):
        r = self.client.write_register(HR_CONTROL, value, slave=self.unit)
        if r.isError():
            raise IOError(f"write control: {r}")

    def u32(self, regs, a):
        hi, lo = (regs[a], regs[a + 1]) if self.high_first else (regs[a + 1], regs[a])
        return (hi << 16) | lo

    def f32(self, regs, a):
        return struct.unpack(">f", struct.pack(">I", self.u32(regs, a)))[0]

    def decode(self, regs):
        code = RESULT_CODES.get(regs[6], str(regs[6]))
        out = {"result_id": self.u32(regs, 4), "acquisition_id": self.u32(regs, 2),
               "status": code}
        if code == "match":
            names = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
            for i, n in enumerate(names):
                out[n] = round(self.f32(regs, 10 + 2 * i), 3)
            out["score"] = round(self.f32(regs, 34), 4)
            out["lines_matched"] = regs[37]
            out["view_class"] = regs[40]
            out["pose_sigma_px"] = regs[46] / 100.0
            out["edge_contrast"] = regs[47] / 10.0
        elif code == "reject":
            out["reason"] = REJECT_REASONS.get(regs[7], str(regs[7]))
        else:
            out["error"] = ERROR_CODES.get(regs[8], str(regs[8]))
        out["processing_us"] = self.u32(regs, 38)
        return out

    def wait(self, predicate, timeout_s, what):
        end = time.monotonic() + timeout_s
        while True:
            regs = self.read()
            if predicate(regs):
                return regs
            if time.monotonic() > end:
                raise TimeoutError(f"timed out after {timeout_s} s waiting for {what} "
                                   f"(status 0x{regs[0]:04x}, error "
                                   f"{ERROR_CODES.get(regs[8], regs[8])})")


def run(args):
    plc = Plc(args.host, args.port, args.word_order, args.unit)
    regs = plc.read()
    if regs[0] & ST_RESULT_VALID:  # a result left over from before: acknowledge it
        plc.write_control(CTL_ENABLE | CTL_ACK)
    plc.write_control(CTL_ENABLE)
    latencies = []
    counts = {"match": 0, "reject": 0, "fault": 0}
    done = 0
    while args.cycles == 0 or done < args.cycles:
        regs = plc.wait(lambda r: r[0] & ST_READY or r[8] == ERR_SOURCE_ENDED, args.timeout,
                        "READY")
        if not regs[0] & ST_READY:
            if args.until_end:
                break
            raise RuntimeError("the camera source ended")
        last_id = plc.u32(regs, 4)
        t0 = time.monotonic()
        plc.write_control(CTL_ENABLE | CTL_TRIGGER)
        regs = plc.wait(lambda r: r[0] & ST_RESULT_VALID and plc.u32(r, 4) != last_id,
                        args.timeout, "RESULT VALID")
        latencies.append((time.monotonic() - t0) * 1000.0)
        result = plc.decode(regs)
        result["cycle_ms"] = round(latencies[-1], 3)
        if args.until_end and result.get("error") == "source_ended":
            latencies.pop()  # the trigger that found the end of the replay is not a cycle
            plc.write_control(CTL_ENABLE | CTL_ACK)
            break
        counts[result["status"]] = counts.get(result["status"], 0) + 1
        plc.write_control(CTL_ENABLE | CTL_TRIGGER | CTL_ACK)
        plc.wait(lambda r: not r[0] & ST_RESULT_VALID, args.timeout, "RESULT VALID to clear")
        plc.write_control(CTL_ENABLE)
        done += 1
        if args.json:
            print(json.dumps(result), flush=True)
        elif result["status"] == "match":
            print(f"#{result['result_id']:4d} match  x {result['x_mm']:8.2f} y {result['y_mm']:8.2f}"
                  f" z {result['z_mm']:8.2f} mm  rx {result['rx_deg']:7.2f} ry {result['ry_deg']:7.2f}"
                  f" rz {result['rz_deg']:7.2f} deg  score {result['score']:.2f}"
                  f"  sigma {result['pose_sigma_px']:.2f} px  contrast {result['edge_contrast']:.1f}"
                  f"  {result['cycle_ms']:6.2f} ms",
                  flush=True)
        else:
            why = result.get("reason", result.get("error"))
            print(f"#{result['result_id']:4d} {result['status']:6s} {why}"
                  f"  {result['cycle_ms']:6.2f} ms", flush=True)
    plc.write_control(0)
    latencies.sort()
    summary = {"cycles": done, **counts}
    if latencies:
        summary["cycle_ms_p50"] = round(latencies[len(latencies) // 2], 3)
        summary["cycle_ms_p99"] = round(latencies[min(len(latencies) - 1,
                                                      int(0.99 * len(latencies)))], 3)
    print(("summary " if not args.json else "") + json.dumps(summary), file=sys.stderr)
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=1502)
    p.add_argument("--unit", type=int, default=255)
    p.add_argument("--cycles", type=int, default=0, help="0 = until stopped or the source ends")
    p.add_argument("--until-end", action="store_true",
                   help="stop (exit 0) when the camera source ends")
    p.add_argument("--timeout", type=float, default=5.0, help="[s] per handshake step")
    p.add_argument("--word-order", choices=["high_first", "low_first"], default="high_first")
    p.add_argument("--json", action="store_true", help="one JSON object per result")
    args = p.parse_args()
    try:
        return run(args)
    except ConnectionError as e:
        print(f"tribors_plc: {e}", file=sys.stderr)
        return 2
    except (TimeoutError, IOError, RuntimeError) as e:
        print(f"tribors_plc: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
