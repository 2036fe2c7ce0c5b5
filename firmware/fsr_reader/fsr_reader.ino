// fsr_reader: stream the raw ADC of a force-sensitive resistor divider to the host.
//
// Circuit (Arduino UNO): 5V -- FSR 402 -- A0 -- R_ref (3 kOhm) -- GND, so
// V(A0) = R_ref / (R_ref + R_FSR) * 5 V. Force is computed on the host
// (dough_framework/hardware/fsr.py); this sketch only reports counts.
//
// Serial: 115200 baud, 8N1, lines end in "\r\n".
//   READY,fsr_reader,<version>   once after every reset (opening the port resets an UNO)
//                                and again whenever the host sends '?'
//   F,<seq>,<adc>                one reading every PERIOD_MS; seq counts from 0 after
//                                reset (unsigned 32 bit), adc is 0..1023
// Nothing else is ever printed, so every other line on the host side is garbage.

const char VERSION[] = "1.0.0";
const unsigned long BAUD = 115200;
const unsigned long PERIOD_MS = 20;  // 50 Hz
const uint8_t FSR_PIN = A0;
const uint8_t OVERSAMPLE = 4;  // readings averaged per line (still reported in 0..1023)

unsigned long seq = 0;
unsigned long next_ms = 0;

void announce() {
  Serial.print("READY,fsr_reader,");
  Serial.println(VERSION);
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
  Serial.print("F,");
  Serial.print(seq);
  Serial.print(',');
  Serial.println(sum / OVERSAMPLE);
  seq++;
}
