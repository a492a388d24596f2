//! The JSON Schemas of the MCAP messages, embedded from `schemas/` so that the text written
//! into every MCAP Schema record is exactly the file in the repository.

/// A message type of the store layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageSchema {
    /// `bridgebounds.SensorSample` (`schemas/sensor_sample.json`).
    SensorSample,
    /// `bridgebounds.RoadProfileSample` (`schemas/road_profile_sample.json`).
    RoadProfileSample,
    /// `bridgebounds.Run` (`schemas/run.json`).
    Run,
    /// `bridgebounds.BoundsSample` (`schemas/bounds_sample.json`).
    BoundsSample,
}

/// Schema text of `schemas/sensor_sample.json`.
pub const SENSOR_SAMPLE: &str = include_str!("../../../schemas/sensor_sample.json");
/// Schema text of `schemas/road_profile_sample.json`.
pub const ROAD_PROFILE_SAMPLE: &str = include_str!("../../../schemas/road_profile_sample.json");
/// Schema text of `schemas/run.json`.
pub const RUN: &str = include_str!("../../../schemas/run.json");
/// Schema text of `schemas/bounds_sample.json`.
pub const BOUNDS_SAMPLE: &str = include_str!("../../../schemas/bounds_sample.json");
/// Schema text of `schemas/campaign.schema.json` (the manifest; not an MCAP message).
pub const CAMPAIGN_MANIFEST: &str = include_str!("../../../schemas/campaign.schema.json");

impl MessageSchema {
    /// All message schemas.
    pub const ALL: [MessageSchema; 4] = [
        MessageSchema::SensorSample,
        MessageSchema::RoadProfileSample,
        MessageSchema::Run,
        MessageSchema::BoundsSample,
    ];

    /// The MCAP schema name (also the schema's `title`).
    pub fn name(self) -> &'static str {
        match self {
            Self::SensorSample => "bridgebounds.SensorSample",
            Self::RoadProfileSample => "bridgebounds.RoadProfileSample",
            Self::Run => "bridgebounds.Run",
            Self::BoundsSample => "bridgebounds.BoundsSample",
        }
    }

    /// The JSON Schema text.
    pub fn text(self) -> &'static str {
        match self {
            Self::SensorSample => SENSOR_SAMPLE,
            Self::RoadProfileSample => ROAD_PROFILE_SAMPLE,
            Self::Run => RUN,
            Self::BoundsSample => BOUNDS_SAMPLE,
        }
    }

    /// The schema encoding of the MCAP Schema record.
    pub const ENCODING: &'static str = "jsonschema";
    /// The message encoding of the channels.
    pub const MESSAGE_ENCODING: &'static str = "json";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_json_with_matching_titles() {
        for s in MessageSchema::ALL {
            let v: serde_json::Value =
                serde_json::from_str(s.text()).unwrap_or_else(|e| panic!("{}: {e}", s.name()));
            assert_eq!(v["title"], s.name());
        }
        let _: serde_json::Value = serde_json::from_str(CAMPAIGN_MANIFEST).unwrap();
    }
}
