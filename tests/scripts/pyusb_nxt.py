#!/usr/bin/env python3
"""An NXT client in Python with pyusb, the way common NXT host libraries talk to a brick
over USB (reset, set configuration, claim interface 0, bulk 0x01 out and 0x82 in). Run
under `nxtemu --usb -- /usr/bin/python3 pyusb_nxt.py` it checks the emulated brick:
device info, battery, a motor turn with the tacho read back, and a compass heading.
Prints one line per check; exits 1 on the first failure."""
import struct
import sys
import time

import usb.core
import usb.util


def fail(msg):
    print("FAIL", msg)
    sys.exit(1)


dev = usb.core.find(idVendor=0x0694, idProduct=0x0002)
if dev is None:
    fail("no NXT on the bus")
dev.reset()
dev.set_configuration()
usb.util.claim_interface(dev, 0)


def call(telegram, reply_len):
    dev.write(0x01, bytes(telegram), 1000)
    reply = bytes(dev.read(0x82, 64, 1000))
    if len(reply) != reply_len or reply[0] != 0x02 or reply[1] != telegram[1]:
        fail(f"reply {reply.hex()} to {bytes(telegram).hex()}")
    return reply


def send(telegram):
    dev.write(0x01, bytes(telegram), 1000)


info = call([0x01, 0x9B], 33)
name = info[3:18].split(b"\0")[0].decode()
address = ":".join(f"{b:02X}" for b in info[18:24])
print("name", name, "address", address)
if not address.startswith("00:16:53"):
    fail("address")

battery = struct.unpack("<H", call([0x00, 0x0B], 5)[3:5])[0]
print("battery", battery)
if not 4000 < battery < 10000:
    fail("battery")

# Motor A at power 60 (MOTORON | BRAKE, RUNNING), then brake, then read the rotation count.
send([0x80, 0x04, 0x00, 60, 0x03, 0x00, 0x00, 0x20, 0, 0, 0, 0])
time.sleep(0.4)
send([0x80, 0x04, 0x00, 0, 0x03, 0x00, 0x00, 0x20, 0, 0, 0, 0])
time.sleep(0.1)
state = call([0x00, 0x06, 0x00], 25)
rotation = struct.unpack("<i", state[21:25])[0]
print("rotation", rotation)
if rotation < 30:
    fail("the motor did not turn")

# The compass on port 1: LOWSPEED_9V, settle, then a 2-byte read of 0x42 polled with LSREAD.
call([0x00, 0x05, 0x00, 0x0B, 0x00], 3)
time.sleep(0.1)
send([0x80, 0x0F, 0x00, 0x02, 0x02, 0x02, 0x42])
for _ in range(100):
    reply = bytes((dev.write(0x01, bytes([0x00, 0x10, 0x00]), 1000), dev.read(0x82, 64, 1000))[1])
    if reply[2] == 0x00:
        break
    if reply[2] != 0x20:
        fail(f"LSREAD status {reply[2]:#x}")
    time.sleep(0.002)
else:
    fail("the compass stayed pending")
heading = 2 * reply[4] + reply[5]
print("heading", heading)
if not 0 <= heading < 360:
    fail("heading")
usb.util.release_interface(dev, 0)
print("OK")
