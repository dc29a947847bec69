"""The host link, in layers that import one way (host/tests/test_link_imports.py), over
bipedq_core.framing (COBS frames, CRC): pacing (pure), port (LinkPort: bytes), channel (Channel: requests and replies), transfer
(TableTransfer: the table upload and read), client (RobotLink: the robot's requests)."""
