"""What a HIL robot's daemon is plugged into: the world's camera, firmware and radio.

One world process serves every robot over three kinds of links, each the real protocol the
daemon speaks on a robot:

- **camera**: a Unix stream socket speaking length-prefixed msgpack (:mod:`robot_runtime.wire`):
  ``{"op": "hello", "robot": R, "role": "camera"}``, then ``{"op": "next"}`` ->
  ``{"op": "frame", "index", "t", "jpeg"}`` or ``{"op": "end"}``. A ``next`` also says "I am done
  with my previous frame": in **lock-step** the world advances only when every robot asked.
- **firmware**: a real pseudo-terminal per robot, with the reference firmware
  (:class:`firmware_bridge.firmware.FirmwareCore`) on the master side and the line's throughput
  emulated; the daemon opens the slave as its serial port (``pty:///dev/pts/N``).
- **radio**: the same socket with ``"role": "radio"``: ``{"op": "send", "ch", "p"}`` -> ``{"op":
  "ack"}``; deliveries arrive as ``{"op": "recv", "ch", "p"}``, gated by the robots' true distance,
  loss and bandwidth (:mod:`hil.wiring.radio`).
"""
