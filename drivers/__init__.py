"""Where samples come from: BNO055 UART, serial text, USB-HID, replay, simulator."""
