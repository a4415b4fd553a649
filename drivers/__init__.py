"""Where samples come from, behind one `Source` protocol (source.py): the BNO055 over its UART
protocol, a sketch's text lines, USB-HID reports, a replayed session step and the simulator; the
chip's emulator on a pseudo-terminal; and headless capture into session steps."""
