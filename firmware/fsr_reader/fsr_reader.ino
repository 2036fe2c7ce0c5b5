// fsr_reader: stream the raw ADC of a force-sensitive resistor divider to the host.
//
// Circuit (Arduino UNO): 5V -- FSR 402 -- A0 -- R_ref (3 kOhm) -- GND, so
// V(A0) = R_ref / (R_ref + R_FSR) * 5 V. Force is computed on the host
// (dough_framework/hardware/fsr.py); this sketch only reports counts.
//
// Serial: 115200 baud, 8N1, lines end in "\r\n"; every line ends in "*XX", two
// upper-case hex digits of the XOR of all payload bytes before the '*' (NMEA style),
// so the host rejects a line with a corrupted digit.
//   READY,fsr_reader,<version>*XX   once after every reset (opening the port resets an
//                                   UNO) and again whenever the host sends '?'
//   F,<seq>,<adc>*XX                one reading every PERIOD_MS; seq counts from 0 after
//                                   reset (unsigned 32 bit), adc is 0..1023
// Nothing else is ever printed, so every other line on the host side is garbage.
// Firmware 1.0.x sent the same lines without "*XX"; the host still reads them, flagged.

const char VERSION[] = "1.1.0";
const unsigned long BAUD = 115200;
const unsigned long PERIOD_MS = 20;  // 50 Hz
const uint8_t FSR_PIN = A0;
const uint8_t OVERSAMPLE = 4;  // readings averaged per line (still reported in 0..1023)

unsigned long seq = 0;
unsigned long next_ms = 0;

// One line: the payload, '*', the XOR checksum in two hex digits, "\r\n".
void send_line(const char *payload) {
  uint8_t sum = 0;
  for (const char *c = payload; *c != '\0'; c++) {
    sum ^= (uint8_t)*c;
  }
  const char HEX_DIGITS[] = "0123456789ABCDEF";
  Serial.print(payload);
  Serial.print('*');
  Serial.print(HEX_DIGITS[sum >> 4]);
  Serial.println(HEX_DIGITS[sum & 0x0F]);
}

void announce() {
  char line[40];
  snprintf(line, sizeof(line), "READY,fsr_reader,%s", VERSION);
  send_line(line);
}

void setup() {
  Serial.begin(BAUD);
  analogRead(FSR_PIN);  // the first conversion after power-up is discarded
  announce();
  next_ms = millis();
}

void loop() {
  while (Serial.available() > 0) {
    if (Serial.read() == '?') {
      announce();
    }
  }
  unsigned long now = millis();
  if ((long)(now - next_ms) < 0) {
    return;
  }
  next_ms += PERIOD_MS;
  unsigned int sum = 0;
  for (uint8_t i = 0; i < OVERSAMPLE; i++) {
    sum += analogRead(FSR_PIN);
  }
  char line[32];
  snprintf(line, sizeof(line), "F,%lu,%u", seq, sum / OVERSAMPLE);
  send_line(line);
  seq++;
}
