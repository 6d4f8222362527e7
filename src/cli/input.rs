//! `teleswarm input keyboard`: the terminal steers a live run (src/keyboard.rs).

use super::flags::{InputArgs, InputDevice};
use anyhow::Result;
use teleswarm::keyboard::{KeyboardTarget, steer};

pub fn run(args: &InputArgs) -> Result<()> {
    match &args.device {
        InputDevice::Keyboard(k) => {
            // Refused before anything connects.
            teleswarm_config::parse_endpoint(&k.connect).map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
            teleswarm_proto::Keys::new(&k.run).map_err(|e| anyhow::anyhow!("--run: {e}"))?;
            let scenario = match &k.scenario {
                Some(path) => teleswarm_config::load_file(path).map_err(|e| anyhow::anyhow!("--scenario: {e}"))?,
                None => teleswarm_config::default_scenario(),
            };
            let target = KeyboardTarget::new(scenario.operator.workspace_half_m, k.step_mm * 1e-3)?;
            let tls = scenario.checked_tls_identity(teleswarm_runner::acl::INPUT).map_err(anyhow::Error::msg)?;
            steer(&k.connect, tls, &k.run, target, k.rate_hz)
        }
    }
}
