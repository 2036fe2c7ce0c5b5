"""Host side of real hardware: FSR conversion, reader clock, the tactile experiment."""
