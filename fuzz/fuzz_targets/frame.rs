//! The fixed-layout frame decoders of `shared::frame` on any bytes, and the
//! configuration check behind them: a configuration frame is accepted only
//! when it validates, and an accepted one survives a round trip.
#![no_main]

use controller::Config;
use libfuzzer_sys::fuzz_target;
use shared::frame::{CommandFrame, ConfigAck, ConfigFrame, StateFrame, ACK_BYTES, COMMAND_BYTES, CONFIG_BYTES, STATE_BYTES};

fn take<const N: usize>(data: &[u8]) -> [u8; N] {
    let mut b = [0u8; N];
    for (i, x) in data.iter().take(N).enumerate() {
        b[i] = *x;
    }
    b
}

fuzz_target!(|data: &[u8]| {
    let fr = ConfigFrame::from_bytes(&take::<CONFIG_BYTES>(data));
    if let Ok(c) = Config::<f64>::from_frame(&fr) {
        assert!(c.validate().is_ok());
        let again = Config::<f64>::from_frame(&ConfigFrame::from_bytes(&c.to_frame(fr.nonce).to_bytes())).expect("round trip refused");
        assert_eq!(again.gains.to_words().map(f64::to_bits), c.gains.to_words().map(f64::to_bits));
    }
    let st = StateFrame::from_bytes(&take::<STATE_BYTES>(data));
    assert_eq!(StateFrame::from_bytes(&st.to_bytes()).to_bytes(), st.to_bytes());
    let cmd = CommandFrame::from_bytes(&take::<COMMAND_BYTES>(data));
    assert_eq!(CommandFrame::from_bytes(&cmd.to_bytes()).to_bytes(), cmd.to_bytes());
    let _ = ConfigAck::from_bytes(&take::<ACK_BYTES>(data)).reason_str().len();
});
