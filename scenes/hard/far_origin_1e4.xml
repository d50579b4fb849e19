<!-- Hard case: geometry far from the origin. A ball, a box on the ground and a
     plate 1/64 thick hovering 1/4 above it, all moved by ($offset, $offset,
     $offset) = 10000. Every coordinate is exact in float32 at that offset, so the
     scene is exactly the offset-0 scene moved: the truth (and ideally the raster)
     must give the same answer as with offset 0. Mitsuba's own spawn_ray offset
     there is (1 + 10000) * 1500 * 2^-24 (about 0.89 units) and would skip the plate.
     Spot light 0, directional light 1. Written for shadowcheck. -->
<scene version="3.0.0">
    <default name="offset" value="10000"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="5.5, 4.5, 6.5" target="0, 0.5, 0" up="0, 1, 0"/>
            <translate x="$offset" y="$offset" z="$offset"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="35"/>
        <transform name="to_world">
            <lookat origin="-3.5, 5, 2.5" target="0, 0, 0" up="0, 1, 0"/>
            <translate x="$offset" y="$offset" z="$offset"/>
        </transform>
    </emitter>
    <emitter type="directional" id="sun">
        <vector name="direction" value="0.5, -1, -0.25"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <matrix value="4 0 0 0  0 0 4 0  0 -4 0 0  0 0 0 1"/>
            <translate x="$offset" y="$offset" z="$offset"/>
        </transform>
    </shape>
    <shape type="sphere" id="ball">
        <transform name="to_world">
            <scale value="0.75"/>
            <translate x="1.125" y="0.75" z="0.5"/>
            <translate x="$offset" y="$offset" z="$offset"/>
        </transform>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.5"/>
            <translate x="-1" y="0.5" z="-1.25"/>
            <translate x="$offset" y="$offset" z="$offset"/>
        </transform>
    </shape>
    <shape type="cube" id="thin_plate">
        <transform name="to_world">
            <scale x="0.5" y="0.0078125" z="0.5"/>
            <translate x="-0.75" y="0.25" z="1"/>
            <translate x="$offset" y="$offset" z="$offset"/>
        </transform>
    </shape>
</scene>
