<!-- Hard case: coplanar and nearly coplanar overlapping surfaces. Two "decals"
     lie exactly in the ground plane (they z-fight with it and with each other),
     one floats 1e-4 and one 1e-5 above it, one sinks 1e-5 below it, and a ball
     shadows the whole patch. Which coincident surface a pixel sees is arbitrary;
     its light state must not be. Spot light 0, directional light 1.
     Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="4.5, 4.5, 5.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <float name="cutoff_angle" value="35"/>
        <transform name="to_world">
            <lookat origin="-3, 6, 1.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>
    <emitter type="directional" id="sun">
        <vector name="direction" value="0.4, -1, -0.3"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>
    <shape type="rectangle" id="decal_coplanar_a">
        <transform name="to_world">
            <scale value="1.5"/>
            <rotate x="1" angle="-90"/>
            <translate x="-0.75" y="0" z="0.5"/>
        </transform>
    </shape>
    <shape type="rectangle" id="decal_coplanar_b">
        <transform name="to_world">
            <scale value="1.2"/>
            <rotate x="1" angle="-90"/>
            <rotate y="1" angle="30"/>
            <translate x="0.25" y="0" z="0.75"/>
        </transform>
    </shape>
    <shape type="rectangle" id="decal_up_1e-4">
        <transform name="to_world">
            <scale value="0.9"/>
            <rotate x="1" angle="-90"/>
            <translate x="1.5" y="0.0001" z="-1.25"/>
        </transform>
    </shape>
    <shape type="rectangle" id="decal_up_1e-5">
        <transform name="to_world">
            <scale value="0.9"/>
            <rotate x="1" angle="-90"/>
            <translate x="-1.5" y="0.00001" z="-1.5"/>
        </transform>
    </shape>
    <shape type="rectangle" id="decal_down_1e-5">
        <transform name="to_world">
            <scale value="0.9"/>
            <rotate x="1" angle="-90"/>
            <translate x="1.5" y="-0.00001" z="1.75"/>
        </transform>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0.5" y="1.3" z="0"/>
        <float name="radius" value="0.6"/>
    </shape>
</scene>
