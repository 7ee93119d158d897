#!/usr/bin/env python3
"""A robot-side client of `coilpick serve` (protocol 1, docs/formats.md "Vision server"),
standard library only.

Against `coilpick serve --sim` it drives whole picking cycles with the server's simulated arm
(TRIGGER, NEXT, EXECUTE, RESULT) until the box is empty, nothing is left to do or the cycle
limit is reached, and prints a JSON summary. Against a real cell, a robot program does the
same with its own moves in place of EXECUTE: move along the poses NEXT gives, then RESULT.

usage: coilpick_client.py [--host H] [--port P] [--token T] [--max-cycles N]
"""
import argparse
import json
import socket
import sys


class Client:
    """One connection: a request line out, a reply line back."""

    def __init__(self, host, port, timeout_s=120.0):
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.file = self.sock.makefile("rw", newline="")

    def request(self, line):
        self.file.write(line + "\r\n")
        self.file.flush()
        reply = self.file.readline()
        if not reply:
            raise ConnectionError("the server closed the connection")
        return reply.strip()

    def ok(self, line):
        reply = self.request(line)
        if not reply.startswith("OK"):
            raise RuntimeError(f"{line}: {reply}")
        return reply


def fields(reply):
    """The key=value fields of a reply (a quoted value may hold spaces)."""
    out, key, rest = {}, None, reply
    while "=" in rest:
        head, rest = rest.split("=", 1)
        key = head.split()[-1]
        if rest.startswith('"'):
            value, _, rest = rest[1:].partition('"')
        else:
            value, _, rest = rest.partition(" ")
        out[key] = value
    return out


def drive(client, max_cycles):
    """Picking cycles until the box is empty or nothing is left to do; the summary."""
    summary = {"cycles": 0, "picks": 0, "held": 0, "pushes": 0, "end": "cycle limit"}
    for _ in range(max_cycles):
        status = fields(client.ok("STATUS"))
        if status.get("springs_left") == "0":
            summary["end"] = "box empty"
            break
        trigger = fields(client.ok("TRIGGER"))
        move_id = trigger["id"]
        move = client.ok("NEXT")
        summary["cycles"] += 1
        if move.startswith("OK NONE"):
            summary["end"] = "nothing to do: " + fields(move).get("why", "")
            break
        outcome = fields(client.ok(f"EXECUTE {move_id}")).get("outcome")
        if move.startswith("OK PICK"):
            summary["picks"] += 1
            held = outcome == "held"
            summary["held"] += int(held)
            client.ok(f"RESULT {move_id} {'held' if held else 'missed'}")
        else:
            summary["pushes"] += 1
            client.ok(f"RESULT {move_id} {'held' if outcome == 'pushed' else 'not-run'}")
    return summary


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=5020)
    parser.add_argument("--token")
    parser.add_argument("--max-cycles", type=int, default=200)
    args = parser.parse_args()
    client = Client(args.host, args.port)
    version = client.ok("VERSION")
    if version.split()[2] != "1":
        sys.exit(f"protocol {version.split()[2]}, this client speaks 1")
    client.ok("CONTROL" + (f" {args.token}" if args.token else ""))
    summary = drive(client, args.max_cycles)
    client.ok("QUIT")
    json.dump(summary, sys.stdout)
    print()


if __name__ == "__main__":
    main()
