<!-- Hard case: walls thinner than the bias. A 5 mm wall standing on the ground, a
     zero-thickness wall (one rectangle) and a 2 mm plate hovering 2 mm above the
     ground. Any bias larger than the thickness lets light leak through the wall's
     foot and under the plate (peter-panning); too little gives acne on both
     faces. Spot light 0 and directional light 1 both shine at the walls' far side.
     Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="5.5, 4.5, 6.5" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="40"/>
        <transform name="to_world">
            <lookat origin="0.5, 4, -5" target="0, 0, 0.5" up="0, 1, 0"/>
        </transform>
    </emitter>
    <emitter type="directional" id="sun">
        <vector name="direction" value="-0.6, -1, 0.9"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>
    <shape type="cube" id="wall_5mm">
        <transform name="to_world">
            <scale x="1.5" y="0.75" z="0.0025"/>
            <translate x="-0.5" y="0.75" z="0"/>
        </transform>
    </shape>
    <shape type="rectangle" id="wall_zero">
        <transform name="to_world">
            <scale x="1.5" y="0.6" z="1"/>
            <rotate y="1" angle="90"/>
            <translate x="2.5" y="0.6" z="0"/>
        </transform>
    </shape>
    <shape type="cube" id="plate_2mm">
        <transform name="to_world">
            <scale x="0.6" y="0.001" z="0.6"/>
            <translate x="-2" y="0.003" z="2"/>
        </transform>
    </shape>
</scene>
