<!-- Two boxes on a ground plane lit by a projector (Mitsuba's `projector` emitter): a
     perspective light with a rectangular 16:9 frustum (fov 50 deg across; the aspect is
     its irradiance texture's, textures/projector_slide.png, 32 x 18, written by
     scripts/make_textures.py). The frustum's four edges cross the ground in view, so
     the picture holds lit, shadowed and "outside" pixels. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="50"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 7.5, 7.5" target="0, 0, 0.3" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="projector" id="projector">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="1.0, 4.5, 1.5" target="0, 0, 0" up="0, 0, -1"/>
        </transform>
        <texture type="bitmap" name="irradiance">
            <string name="filename" value="textures/projector_slide.png"/>
        </texture>
        <float name="scale" value="20"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4.5"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="cube" id="box">
        <transform name="to_world">
            <scale x="0.5" y="0.5" z="0.5"/>
            <rotate y="1" angle="20"/>
            <translate x="-0.6" y="0.5" z="-0.3"/>
        </transform>
    </shape>

    <shape type="cube" id="post">
        <transform name="to_world">
            <scale x="0.2" y="0.9" z="0.2"/>
            <translate x="0.9" y="0.9" z="0.6"/>
        </transform>
    </shape>
</scene>
