//! OpenStreetMap tags of a drivable way: its road class, speed limit, lanes and direction.
//!
//! Everything here is a pure function of the tags, so that a hand-made graph (tests, the
//! synthetic city) and an OSM extract go through the same rules.

/// The road classes of the features (`class_*` columns, in this order). `*_link` ramps map to
/// their parent class and every other drivable `highway` value to [`RoadClass::Unclassified`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RoadClass {
    /// `highway=motorway`, `motorway_link`.
    Motorway,
    /// `highway=trunk`, `trunk_link`.
    Trunk,
    /// `highway=primary`, `primary_link`.
    Primary,
    /// `highway=secondary`, `secondary_link`.
    Secondary,
    /// `highway=tertiary`, `tertiary_link`.
    Tertiary,
    /// `highway=residential`.
    Residential,
    /// `highway=unclassified` (and any other drivable class).
    Unclassified,
    /// `highway=service`.
    Service,
    /// `highway=living_street`.
    LivingStreet,
}

impl RoadClass {
    /// Every class, in feature-column order.
    pub const ALL: [RoadClass; 9] = [
        RoadClass::Motorway,
        RoadClass::Trunk,
        RoadClass::Primary,
        RoadClass::Secondary,
        RoadClass::Tertiary,
        RoadClass::Residential,
        RoadClass::Unclassified,
        RoadClass::Service,
        RoadClass::LivingStreet,
    ];

    /// The class of a drivable `highway` value, `None` for a value that is not driven on
    /// (footway, cycleway, track, path, construction, ...).
    pub fn from_highway(highway: &str) -> Option<Self> {
        let base = highway.strip_suffix("_link").unwrap_or(highway);
        let linkable = base != highway;
        Some(match base {
            "motorway" => Self::Motorway,
            "trunk" => Self::Trunk,
            "primary" => Self::Primary,
            "secondary" => Self::Secondary,
            "tertiary" => Self::Tertiary,
            "residential" if !linkable => Self::Residential,
            "unclassified" if !linkable => Self::Unclassified,
            "service" if !linkable => Self::Service,
            "living_street" if !linkable => Self::LivingStreet,
            _ => return None,
        })
    }

    /// The OSM name of the class (the feature column is `class_` + this).
    pub fn name(self) -> &'static str {
        match self {
            Self::Motorway => "motorway",
            Self::Trunk => "trunk",
            Self::Primary => "primary",
            Self::Secondary => "secondary",
            Self::Tertiary => "tertiary",
            Self::Residential => "residential",
            Self::Unclassified => "unclassified",
            Self::Service => "service",
            Self::LivingStreet => "living_street",
        }
    }

    /// The speed limit assumed when `maxspeed` is missing or unreadable, km/h (typical
    /// European urban and rural limits).
    pub fn default_speed(self) -> f64 {
        match self {
            Self::Motorway => 110.0,
            Self::Trunk => 80.0,
            Self::Primary => 60.0,
            Self::Secondary => 50.0,
            Self::Tertiary => 50.0,
            Self::Residential => 30.0,
            Self::Unclassified => 40.0,
            Self::Service => 20.0,
            Self::LivingStreet => 10.0,
        }
    }

    /// Lanes per direction of travel assumed when the way has no `lanes` tag.
    pub fn default_lanes(self) -> f64 {
        match self {
            Self::Motorway | Self::Trunk | Self::Primary => 2.0,
            _ => 1.0,
        }
    }

    /// The reward's cost per unit of travel time ([`super::reward`]): drivers prefer big roads,
    /// so a second on a motorway costs less than a second on a residential street.
    pub fn cost_weight(self) -> f64 {
        match self {
            Self::Motorway => 0.6,
            Self::Trunk => 0.7,
            Self::Primary => 0.8,
            Self::Secondary => 0.9,
            Self::Tertiary => 1.0,
            Self::Unclassified => 1.2,
            Self::Residential => 1.5,
            Self::Service => 2.0,
            Self::LivingStreet => 2.5,
        }
    }
}

/// Which ways along a way's node list a vehicle may drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Both ways.
    Both,
    /// Only in the order of the way's nodes (`oneway=yes`).
    Forward,
    /// Only against the order of the way's nodes (`oneway=-1`).
    Backward,
}

impl Direction {
    /// Whether the way may be driven in node order.
    pub fn forward(self) -> bool {
        self != Self::Backward
    }
    /// Whether the way may be driven against node order.
    pub fn backward(self) -> bool {
        self != Self::Forward
    }
}

/// A drivable way of a [`super::RoadGraph`]: its nodes and what its tags say.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadWay {
    /// Indices into [`super::RoadGraph::nodes`], in the way's order.
    pub nodes: Vec<u32>,
    /// The road class.
    pub class: RoadClass,
    /// Speed limit, km/h (positive).
    pub maxspeed: f64,
    /// Lanes when driving in node order (per direction of travel, positive).
    pub lanes_forward: f64,
    /// Lanes when driving against node order.
    pub lanes_backward: f64,
    /// Allowed directions.
    pub direction: Direction,
}

impl RoadWay {
    /// A way of `class` with its class's default speed and lanes, drivable `direction`.
    pub fn new(nodes: Vec<u32>, class: RoadClass, direction: Direction) -> Self {
        Self {
            nodes,
            class,
            maxspeed: class.default_speed(),
            lanes_forward: class.default_lanes(),
            lanes_backward: class.default_lanes(),
            direction,
        }
    }

    /// The way of these OSM tags, or `None` when it is not drivable: `highway` not among the
    /// drivable classes ([`RoadClass::from_highway`]), `area=yes`, `access=no|private` or
    /// `motor_vehicle=no|private`.
    ///
    /// `maxspeed`: [`parse_maxspeed`], else the class default. `lanes`: `lanes:forward` and
    /// `lanes:backward` when present; else `lanes` (all of them on a oneway, half each way on
    /// a two-way road, at least 1); else the class default. Direction: [`parse_oneway`].
    pub fn from_tags(nodes: Vec<u32>, tags: &[(&str, &str)]) -> Option<Self> {
        let tag = |k: &str| tags.iter().find(|(key, _)| *key == k).map(|(_, v)| *v);
        let class = RoadClass::from_highway(tag("highway")?)?;
        if tag("area") == Some("yes")
            || matches!(tag("access"), Some("no" | "private"))
            || matches!(tag("motor_vehicle"), Some("no" | "private"))
        {
            return None;
        }
        let direction = parse_oneway(
            tag("oneway"),
            tag("junction"),
            tag("highway") == Some("motorway"),
        );
        let maxspeed = tag("maxspeed")
            .and_then(parse_maxspeed)
            .unwrap_or(class.default_speed());
        let total = tag("lanes").and_then(parse_lanes);
        let one_way = direction != Direction::Both;
        let each = match total {
            Some(n) if one_way => n,
            Some(n) => (n / 2.0).max(1.0),
            None => class.default_lanes(),
        };
        let lanes_forward = tag("lanes:forward").and_then(parse_lanes).unwrap_or(each);
        let lanes_backward = tag("lanes:backward").and_then(parse_lanes).unwrap_or(each);
        Some(Self {
            nodes,
            class,
            maxspeed,
            lanes_forward,
            lanes_backward,
            direction,
        })
    }
}

/// The direction of `oneway` (`yes|true|1`: forward, `-1|reverse`: backward, `no|false|0`:
/// both). Without a recognised value, `junction=roundabout|circular` and motorways are oneway
/// forward and everything else two-way.
pub fn parse_oneway(oneway: Option<&str>, junction: Option<&str>, motorway: bool) -> Direction {
    match oneway.map(str::trim) {
        Some("yes" | "true" | "1") => Direction::Forward,
        Some("-1" | "reverse") => Direction::Backward,
        Some("no" | "false" | "0") => Direction::Both,
        _ if matches!(junction, Some("roundabout" | "circular")) || motorway => Direction::Forward,
        _ => Direction::Both,
    }
}

/// A `maxspeed` value in km/h: `50`, `50 mph`, `30;50` (the first), `80 km/h`; `None` for
/// what is not a number in (0, 200] (`none`, `walk`, `RU:urban`, ...), which takes the class
/// default.
pub fn parse_maxspeed(value: &str) -> Option<f64> {
    let first = value.split(';').next()?.trim();
    let (number, factor) = match first.strip_suffix("mph") {
        Some(n) => (n.trim(), 1.609_344),
        None => (
            first
                .strip_suffix("km/h")
                .or_else(|| first.strip_suffix("kmh"))
                .unwrap_or(first)
                .trim(),
            1.0,
        ),
    };
    let v = number.parse::<f64>().ok()? * factor;
    (v > 0.0 && v <= 200.0).then_some(v)
}

/// A `lanes` value: the first number of `2` or `2;3`, in (0, 20]; `None` otherwise.
pub fn parse_lanes(value: &str) -> Option<f64> {
    let v = value.split(';').next()?.trim().parse::<f64>().ok()?;
    (v > 0.0 && v <= 20.0).then_some(v)
}
