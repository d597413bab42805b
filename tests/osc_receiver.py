"""An OSC 1.0 reader independent of liblo: receives UDP packets on 127.0.0.1,
decodes bundles and messages (types s, f, i), and writes them as JSON:
{"packets": one list of [address, [args]] per packet, "times": each packet's
arrival in seconds}. Usage: osc_receiver.py PORT_FILE OUT.json
IDLE_S: the chosen port goes to PORT_FILE; it stops IDLE_S seconds after the
last packet (or 120 s after starting with none)."""
import json
import socket
import struct
import sys
import time


def padded_string(data, i):
    end = data.index(b"\0", i)
    return data[i:end].decode(), (end + 4) & ~3


def message(data):
    address, i = padded_string(data, 0)
    tags, i = padded_string(data, i)
    assert tags.startswith(","), tags
    args = []
    for t in tags[1:]:
        if t == "f":
            args.append(struct.unpack(">f", data[i:i + 4])[0])
            i += 4
        elif t == "i":
            args.append(struct.unpack(">i", data[i:i + 4])[0])
            i += 4
        elif t == "s":
            s, i = padded_string(data, i)
            args.append(s)
        else:
            raise ValueError("OSC type %r" % t)
    assert i == len(data), (address, i, len(data))
    return [address, args]


def packet(data):
    if not data.startswith(b"#bundle\0"):
        return [message(data)]
    out, i = [], 16  # "#bundle\0" and the 8-byte time tag
    while i < len(data):
        (size,) = struct.unpack(">i", data[i:i + 4])
        out.extend(packet(data[i + 4:i + 4 + size]))
        i += 4 + size
    return out


def main():
    port_file, out_path, idle = sys.argv[1], sys.argv[2], float(sys.argv[3])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    with open(port_file + ".tmp", "w") as f:
        f.write(str(sock.getsockname()[1]))
    import os
    os.replace(port_file + ".tmp", port_file)
    packets, times, deadline = [], [], time.time() + 120
    while True:
        sock.settimeout(max(0.01, deadline - time.time()))
        try:
            data, _ = sock.recvfrom(65536)
        except socket.timeout:
            break
        times.append(time.time())
        packets.append(packet(data))
        deadline = time.time() + idle
    json.dump({"packets": packets, "times": times}, open(out_path, "w"))


main()
